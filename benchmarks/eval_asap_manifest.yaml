# ASAP's released kick / jump-forward clips (G1 23-DOF, PHC-retargeted, MIT) for `rpgkit eval`, in the
# order of the ASAP experts mimic_kick_level1.onnx, mimic_jump_forward_level1.onnx. Paths are relative
# to this file and point into the team's real-data folder ../shared/data (the default RPGKIT_DATA).
motions:
  - file: ../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl
    skill: kick
  - file: ../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
    skill: jump_forward
