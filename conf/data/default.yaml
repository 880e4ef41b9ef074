_target_: terrain.datamodules.TerrainDataModule
_convert_: all
scene: ${scene}
data_dir: ${paths.data_dir}
cache_dir: ${paths.cache_dir}
features:
  sample_rate: 22050     # null keeps the file's rate (e.g. a 200 Hz vibration channel)
  n_mfcc: 26
  n_mels: 26
  window_s: 2.8
  n_fft: 65536
  preemphasis: 0.97
  image_size: 128
  crop_size: 128         # centre crop in source pixels; null = the largest centred square
  audio_tolerance_s: 0.1
batch_size: 64
eval_batch_size: 256
num_workers: 0
frame_stride: 1          # set per stage from ${stages}
val_fraction: 0.1
pin_memory: false
