num_envs: 64
torch_threads: 1
save_interval: 50
env:
  num_threads: 2
