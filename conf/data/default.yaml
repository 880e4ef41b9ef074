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
# Each fitting stage trains on every n-th frame of the fit block (neighbouring frames at 30 fps are near duplicates);
# the stage is the one the fitted LightningModule declares (its `stage` attribute). Encoding, clustering and the
# test always use every frame.
frame_stride:
  representation: 2
  classifier: 3
val_fraction: 0.1
pin_memory: false
