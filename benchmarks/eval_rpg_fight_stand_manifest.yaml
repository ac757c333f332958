# The four skills the committed runs/rpg_fight_stand experts and the runs/rpg_gate_stand gate were trained
# on (datasets/manifests/rpg_fight.yaml at their git revision f0b6a86: sword was then PBHC
# Horse-stance_punch and kick PBHC Side_kick; the manifest now uses the Bandai slash and ASAP's kick), and the
# clips runs/rpg_fight_stand/config.yaml names. For `rpgkit eval` of those runs
# (benchmarks/results/eval_rpg_gate.*). Paths are relative to this file (../shared/data = RPGKIT_DATA).
motions:
  - file: ../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
    skill: jump
  - file: ../../shared/data/pbhc/Hooks_punch.pkl
    skill: punch
  - file: ../../shared/data/pbhc/Horse-stance_punch.pkl
    skill: sword
  - file: ../../shared/data/pbhc/Side_kick.pkl
    skill: kick
