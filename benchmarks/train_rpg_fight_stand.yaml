# RPG training of the four fighting skills on a 2-core CPU, started from rpgkit's stand policy
# (runs/rpg_fight_stand). As benchmarks/train_rpg_fight.yaml, plus:
# - init_from: every expert's actor starts as rpgkit/assets/stand.pt (same observations, gains and
#   MLP widths), so the experts do not spend their first million steps learning not to fall;
# - init_noise_std 0.3 instead of 0.8: at 0.8 (x 0.25 action scale, 0.2 rad per joint per step) the
#   exploration noise alone topples a 64-world CPU run's robots within a second.
num_envs: 64
torch_threads: 1
save_interval: 25
init_from: rpgkit/assets/stand.pt
env:
  num_threads: 2
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
