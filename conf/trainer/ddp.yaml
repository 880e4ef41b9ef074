# Lightning DDP. On CPU (testing): trainer=ddp trainer.accelerator=cpu trainer.devices=2 (gloo backend).
defaults:
  - default
accelerator: auto
devices: auto
strategy: ddp
sync_batchnorm: false  # true on GPUs (torch has no CPU SyncBatchNorm)
