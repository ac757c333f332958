# The sword clip of datasets/manifests/rpg_fight.yaml (the retargeted Bandai main slash) alone, for ablation G.
motions:
  - file: ../../datasets/retargeted/bandai_slash_main.npz
    skill: sword
