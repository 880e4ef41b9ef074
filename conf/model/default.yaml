defaults:
  - representation: audio_visual_vae
  - classifier: resnet50
