root_dir: ${hydra:runtime.cwd}
# Generated scenes live in ${paths.data_dir}/synthetic/, recorded scenes in ${paths.data_dir}/<name>/.
data_dir: ${paths.root_dir}/data
cache_dir: ${paths.data_dir}/cache
log_dir: ${paths.root_dir}/outputs
output_dir: ${hydra:runtime.output_dir}
