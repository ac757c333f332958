# The paper's combo (Fig. 4 / Sec. "Validation and Deployment"): jump -> punch -> sword swing -> kick -> walk.
# Played by `rpgkit deploy sim --script datasets/samples/combo.yaml`. Times in seconds; a skill runs while
# its button is held, switching is immediate, and the robot walks (locomotion) when no button is held.
duration: 16.0
events:
  - {at: 0.0, stand: true}
  - {at: 1.0, hold: jump}
  - {at: 3.5, hold: punch}
  - {at: 6.5, hold: sword}
  - {at: 9.5, hold: kick}
  - {at: 12.5, release: true}
  - {at: 13.5, walk: [0.3, 0.0, 0.0]}
