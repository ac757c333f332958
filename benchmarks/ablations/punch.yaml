# One clip for the PPO ablations of docs/training.md (paths relative to this file; data: ../shared/data).
motions:
  - file: ../../../shared/data/pbhc/Hooks_punch.pkl
    skill: punch
