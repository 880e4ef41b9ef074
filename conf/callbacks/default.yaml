pseudo_labels:
  _target_: terrain.callbacks.PseudoLabelCallback
  clusterer: ${clustering}   # makes the pseudo labels
  baselines: ${baselines}    # scored on the same latents (cluster/nmi_<name>); never become labels
  output_dir: ${paths.output_dir}
  every_n_epochs: 5        # also cluster mid-training, only to log cluster/nmi as the VAEs learn
  log_embeddings: true
  max_embedding_points: 1500
  n_jobs: ${if_null:${threads},-1}  # baselines fitted at once in threads: `threads`, or one per core (same labels)
reconstructions:
  _target_: terrain.callbacks.ReconstructionLogger
  n_images: 8
