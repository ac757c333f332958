# ASAP's released kick / jump-forward clips (G1 23-DOF, PHC-retargeted) from the shared test data.
# Run with RPGKIT_DATA pointing at the shared data folder (e.g. ../shared/data).
skills:
  - name: kick
    motion: ${RPGKIT_DATA}/asap/g1/0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl
  - name: jump_forward
    motion: ${RPGKIT_DATA}/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
