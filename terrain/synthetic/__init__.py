"""The scene simulator: synthetic audio-visual terrain scenes, written in the recorded-scene format.

A wheeled platform drives a route of terrain segments. The camera looks at the floor *ahead* of the wheel
(``CAMERA_NEAR_M`` to ``CAMERA_NEAR_M + view height``); the super-directional microphone hears the wheel. Frames are
cut from one ground strip rendered for the whole route, so textures move continuously under the camera; audio is
overlap-add noise shaped by per-class friction spectra, plus joint impacts and crackle at the positions where the
wheel crosses them. What makes the real problem hard is reproduced on purpose, not tuned for the method:

* one class looks different in different places (carpet in several colours, pavement in several stones);
* look-alikes that sound different (grey-brown carpet vs rough concrete; dirt-like pavers vs mulch);
* heading relative to grain / joints changes the sound (joint crossing rate, spectral brightness), so audio
  over-segments a class;
* image noise: feet and legs entering the view, wall edges, lighting drift, motion blur, sensor noise, codec;
* audio noise: speech-like chatter, mains hum, motor whine, speed changes and stops (a stopped wheel is silent);
* ground truth is the terrain at the image centre, which the wheel reaches only later: images lead the audio.

Everything is drawn from one numpy Generator seeded by (seed, preset, split): the same seed gives the same scene.

Rooms: ``route`` (platform geometry, speed, segments), ``looks`` (textures and image nuisances), ``sounds`` (friction,
impacts and audio nuisances), ``library`` (the classes and the paper's scene class lists), ``scene`` (the writer).
Nothing downstream imports this package except the DataModule's "generate if missing": a synthetic scene is read
back exactly like a recording.
"""

from terrain.synthetic.library import CLASS_LIBRARY, SCENE_CLASSES, TerrainClass
from terrain.synthetic.looks import Look
from terrain.synthetic.route import AUDIO_RATE, FPS, Route, Segment, make_route
from terrain.synthetic.scene import (GENERATOR_VERSION, SIZES, generate_scene, looks_unseen_in_train, simulate_split,
                                    planned_route, split_route, synthetic_scene_dir,
                                    true_camera_lag_frames)
from terrain.synthetic.sounds import Sound

__all__ = ["AUDIO_RATE", "CLASS_LIBRARY", "FPS", "GENERATOR_VERSION", "Look", "Route", "SCENE_CLASSES", "SIZES",
           "Segment", "Sound", "TerrainClass", "generate_scene", "looks_unseen_in_train", "make_route", "simulate_split",
           "planned_route", "split_route", "synthetic_scene_dir", "true_camera_lag_frames"]
