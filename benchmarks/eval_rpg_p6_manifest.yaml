# datasets/manifests/rpg_fight_clean.yaml as phases 4-6 of runs/rpg were trained on it (until 2026-12-22:
# the kick was PBHC Side_kick), for scoring their checkpoints (benchmarks/results/eval_rpg_p{4,5,6}_*).
# Paths are relative to this file and point into the team's real-data folder ../shared/data
# (ASAP: MIT; PBHC: CC BY-NC 4.0; the sword: datasets/retargeted/, CC BY-NC 4.0).
motions:
  - file: ../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
    skill: jump
    feet: clean
  - file: ../../shared/data/pbhc/Hooks_punch.pkl
    skill: punch
    feet: clean
  - file: ../datasets/retargeted/bandai_slash_main.npz
    skill: sword
    feet: clean
  - file: ../../shared/data/pbhc/Side_kick.pkl
    skill: kick
    feet: clean
