# The paper's four fighting skills (M = {jump, punch, sword swing, kick}) for `rpgkit train experts`.
# Paths are relative to this file and point into the team's real-data folder ../shared/data next to
# the repository (the default of RPGKIT_DATA); with data elsewhere, copy this manifest next to it.
# Sources and licenses: ../shared/data/README.md (ASAP: MIT; PBHC: CC BY-NC 4.0).
# sword: the retargeted Bandai "slash" clip does not exist yet; PBHC Horse-stance_punch (two-handed
# consecutive strikes from a wide stance) stands in until datasets/retargeted/ has it.
motions:
  - file: ../../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
    skill: jump
  - file: ../../../shared/data/pbhc/Hooks_punch.pkl
    skill: punch
  - file: ../../../shared/data/pbhc/Horse-stance_punch.pkl
    skill: sword
  - file: ../../../shared/data/pbhc/Side_kick.pkl
    skill: kick
