# sword.yaml with the feet cleaned at load time (ablation G).
motions:
  - file: ../../datasets/retargeted/bandai_slash_main.npz
    skill: sword
    feet: clean
