"""The synthetic generator: determinism, the format, and the phenomena that make the problem hard."""

from __future__ import annotations

import filecmp

import numpy as np
import pytest

from terrain.datamodules.features import FeatureConfig, mfcc_per_frame, load_split_features
from terrain.datamodules.scene import iter_frames, read_scene_info
from terrain.synthetic import (AUDIO_RATE, CLASS_LIBRARY, FPS, SCENE_CLASSES, generate_scene,
                                           simulate_split)


def test_paper_class_lists():
    assert SCENE_CLASSES["GHC"] == ("Tile", "Carpet", "Concrete flooring", "Rough concrete")
    assert SCENE_CLASSES["Parking"] == ("Pavement", "Wood deck", "Mulch")
    assert set(SCENE_CLASSES) == {"SH", "NSH", "WH", "GHC", "Garden", "Playground", "Parking"}


def test_same_seed_same_scene(tmp_path, tiny_scene):
    again = generate_scene(tmp_path / "again", "GHC", size="tiny", seed=0)
    other = generate_scene(tmp_path / "other", "GHC", size="tiny", seed=1)
    for split in ("train", "test"):
        assert filecmp.cmp(tiny_scene / split / "audio.wav", again / split / "audio.wav", shallow=False)
        assert filecmp.cmp(tiny_scene / split / "labels.csv", again / split / "labels.csv", shallow=False)
        a = np.stack(list(iter_frames(tiny_scene / split / "video.mp4")))
        b = np.stack(list(iter_frames(again / split / "video.mp4")))
        np.testing.assert_array_equal(a, b)
    assert not filecmp.cmp(tiny_scene / "train" / "audio.wav", other / "train" / "audio.wav", shallow=False)


def test_scene_is_in_the_documented_format(tiny_scene):
    info = read_scene_info(tiny_scene)
    assert info.classes == SCENE_CLASSES["GHC"] and info.fps == FPS
    feats = load_split_features(info, "train", FeatureConfig(), None)
    assert feats.n_frames == 240 and feats.labels is not None and feats.images.shape == (240, 128, 128, 3)


# ------------------------------------------------------------------------------------------ phenomena


def simulate(classes, layout, n_frames=900, speed=0.8, seed=0):
    route, audio, rendered = simulate_split(tuple(classes), n_frames, (1, 2), seed, "test", "train",
                                            layout=layout, speed=speed)
    frames, centre = zip(*rendered)
    mfcc = mfcc_per_frame(audio, AUDIO_RATE, n_frames, FPS)
    return route, np.stack(frames), np.array(centre), mfcc


def segment_means(route, frames, centre, mfcc, k):
    """Mean colour of frames showing segment k, mean MFCC of frames whose whole window hears segment k."""
    wheel = route.frame_wheel_segment
    inside = np.convolve(wheel == k, np.ones(85), mode="same") >= 85  # 2.8 s window wholly on segment k
    return frames[centre == k].reshape(-1, 3).mean(0), mfcc[inside].mean(0)


def classes_of(*names):
    return [CLASS_LIBRARY[n] for n in names], list(names)


def test_one_class_looks_different_in_places_but_sounds_alike():
    names = ("Carpet", "Tile")
    layout = [dict(cls=0, look=0, length=8.0), dict(cls=1, length=8.0), dict(cls=0, look=1, length=8.0),
              dict(cls=1, length=8.0)]
    route, frames, centre, mfcc = simulate(names, layout)
    c_red, a_red = segment_means(route, frames, centre, mfcc, 0)
    c_blue, a_blue = segment_means(route, frames, centre, mfcc, 2)
    _, a_tile = segment_means(route, frames, centre, mfcc, 1)
    assert np.linalg.norm(c_red - c_blue) > 40  # burgundy vs blue carpet, 0..255 RGB
    assert np.linalg.norm(a_red - a_blue) < 0.5 * np.linalg.norm(a_red - a_tile)


@pytest.mark.parametrize("names, looks", [(("Carpet", "Rough concrete"), (2, 0)), (("Pavement", "Mulch"), (2, 0))],
                         ids=["carpet_vs_rough_concrete", "dirt_pavers_vs_mulch"])
def test_look_alikes_sound_different(names, looks):
    # alternate short segments so that both classes see the same lighting drift
    layout = [dict(cls=i % 2, look=looks[i % 2], length=5.0) for i in range(6)]
    route, frames, centre, mfcc = simulate(names, layout)
    cls = np.array([s.cls for s in route.segments])
    colour = [frames[cls[centre] == c].reshape(-1, 3).mean(0) for c in (0, 1)]
    hears = cls[route.frame_wheel_segment]
    sound = [mfcc[hears == c].mean(0) for c in (0, 1)]
    spread = np.mean([mfcc[hears == c].std(0).mean() for c in (0, 1)])
    assert np.linalg.norm(colour[0] - colour[1]) < 15  # mean colours within a few grey levels (0..255)
    assert np.linalg.norm(sound[0] - sound[1]) > 2 * spread


def test_heading_changes_the_sound_of_tiles():
    layout = [dict(cls=0, heading=0.0, length=13.0), dict(cls=0, heading=45.0, length=16.0)]
    route, frames, centre, mfcc = simulate(("Tile",), layout)
    _, a0 = segment_means(route, frames, centre, mfcc, 0)
    _, a45 = segment_means(route, frames, centre, mfcc, 1)
    spread = mfcc[route.frame_wheel_segment == 1].std(0).mean()
    assert np.linalg.norm(a0 - a45) > 2 * spread


def test_camera_sees_a_change_before_the_wheel_hears_it():
    layout = [dict(cls=0, length=4.0), dict(cls=1, length=10.0)]
    route, frames, centre, mfcc = simulate(("Tile", "Carpet"), layout, n_frames=300)
    seen = np.argmax(centre == 1)
    heard = np.argmax(route.frame_wheel_segment == 1)
    assert 0 < seen < heard
    assert abs((heard - seen) / FPS - 0.71 / 0.8) < 0.1  # camera lead 0.71 m at 0.8 m/s


def test_stopped_wheel_is_quiet_and_scene_has_stops_and_nuisances():
    route, audio, rendered = simulate_split(SCENE_CLASSES["GHC"], 2700, (4, 12), 0, "GHC", "train")
    stopped = route.speed < 0.01
    moving = route.speed > 0.4
    assert stopped.mean() > 0.02 and moving.mean() > 0.5  # the default scene stops now and then
    assert np.median(np.abs(audio[stopped])) < 0.3 * np.median(np.abs(audio[moving]))
