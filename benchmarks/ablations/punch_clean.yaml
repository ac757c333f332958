# The punch clip of punch.yaml with its feet cleaned at load time (rpgkit.motionlib.feet: stance feet pinned,
# slides turned into steps, legs re-solved) for ablation G (docs/training.md, "sliding feet").
motions:
  - file: ../../../shared/data/pbhc/Hooks_punch.pkl
    skill: punch
    feet: clean
