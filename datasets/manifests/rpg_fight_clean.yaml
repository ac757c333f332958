# rpg_fight.yaml with every clip's foot skating removed at load (`feet: clean`, rpgkit/motionlib/feet.py;
# docs/training.md, "Reference feasibility: sliding feet"). Otherwise as rpg_fight.yaml:
# the paper's four fighting skills (M = {jump, punch, sword swing, kick}) for `rpgkit train experts`.
# Paths are relative to this file and point into the team's real-data folder ../shared/data next to
# the repository (the default of RPGKIT_DATA); with data elsewhere, copy this manifest next to it.
# Sources and licenses: ../shared/data/README.md (ASAP: MIT; PBHC: CC BY-NC 4.0).
# sword: the main slash (4.0-9.0 s) of the retargeted Bandai slash take (datasets/retargeted/, CC BY-NC 4.0),
# cut with `rpgkit motion cut datasets/retargeted/bandai_slash.npz datasets/retargeted/bandai_slash_main.npz
# --start 4 --end 9 --skill sword`. (The runs before 2026-12-16 used PBHC Horse-stance_punch here.)
# kick: ASAP's released kick clip, the one its expert mimic_kick_level1.onnx tracks, so Table I has ASAP's
# row beside rpgkit's (docs/training.md, "The kick's clip (ablation L)"). (The runs before 2026-12-22
# used PBHC Side_kick here, whose 0.3 m weight shift at 1.7-2.0 s no rpgkit expert learnt to catch.)
motions:
  - file: ../../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
    skill: jump
    feet: clean
  - file: ../../../shared/data/pbhc/Hooks_punch.pkl
    skill: punch
    feet: clean
  - file: ../retargeted/bandai_slash_main.npz
    skill: sword
    feet: clean
  - file: ../../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl
    skill: kick
    feet: clean
