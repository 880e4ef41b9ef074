# Microseconds in the run directory: two runs started in the same second never share a directory.
# resume=<run dir> continues in that directory.
run:
  dir: ${if_null:${oc.select:resume,null},'${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d}_${now:%H-%M-%S-%f}'}
sweep:
  dir: ${paths.log_dir}/${task_name}/multiruns/${now:%Y-%m-%d}_${now:%H-%M-%S-%f}
  subdir: ${hydra.job.num}
job:
  chdir: false
job_logging:
  handlers:
    file:
      filename: ${hydra.runtime.output_dir}/${task_name}.log
