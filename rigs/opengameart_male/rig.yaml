# human_male.obj: skeleton embedded by `depthpuppet rig import` (no skeleton in the file);
# mesh and joints in dm (units), bone-heat weights. Licence: URLs.
name: opengameart_male
units: dm
up: +y
forward: +z
mesh: human_male.obj
joints:
  - {name: hips, parent: null, head: [-0.00480, 9.48993, 0.30486], tail: [0.00000, 9.99495, 0.17516]}
  - {name: spine, parent: hips, head: [0.00000, 9.99495, 0.17516], tail: [0.00000, 11.16038, 0.30343]}
  - {name: chest, parent: spine, head: [0.00000, 11.16038, 0.30343], tail: [0.00000, 13.37469, -0.37554]}
  - {name: neck, parent: chest, head: [0.00000, 13.37469, -0.37554], tail: [0.00000, 14.50196, -0.37554]}
  - {name: head, parent: neck, head: [0.00000, 14.50196, -0.37554], tail: [0.00000, 17.34339, -0.37554]}
  - {name: clavicle.L, parent: chest, head: [0.20811, 12.68098, 0.13208], tail: [0.87549, 12.85441, -0.21477]}
  - {name: upperarm.L, parent: clavicle.L, head: [0.87549, 12.85441, -0.21477], tail: [2.31679, 11.19166, -0.17623]}
  - {name: lowerarm.L, parent: upperarm.L, head: [2.31679, 11.19166, -0.17623], tail: [3.15178, 9.81029, 0.24988]}
  - {name: hand.L, parent: lowerarm.L, head: [3.15178, 9.81029, 0.24988], tail: [3.29070, 9.17877, 0.88585]}
  - {name: upperleg.L, parent: hips, head: [0.83608, 9.48993, 0.30681], tail: [0.79091, 5.28158, 0.34791]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.79091, 5.28158, 0.34791], tail: [0.71408, 0.78115, 0.01240]}
  - {name: foot.L, parent: lowerleg.L, head: [0.71408, 0.78115, 0.01240], tail: [0.76310, 0.34758, 1.67675]}
  - {name: clavicle.R, parent: chest, head: [-0.20811, 12.68098, 0.13208], tail: [-0.87549, 12.85441, -0.21477]}
  - {name: upperarm.R, parent: clavicle.R, head: [-0.87549, 12.85441, -0.21477], tail: [-2.31631, 11.19664, -0.18578]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-2.31631, 11.19664, -0.18578], tail: [-3.15455, 9.81974, 0.23560]}
  - {name: hand.R, parent: lowerarm.R, head: [-3.15455, 9.81974, 0.23560], tail: [-3.30018, 9.19159, 0.87082]}
  - {name: upperleg.R, parent: hips, head: [-0.84568, 9.48993, 0.30290], tail: [-0.80858, 5.28158, 0.33766]}
  - {name: lowerleg.R, parent: upperleg.R, head: [-0.80858, 5.28158, 0.33766], tail: [-0.74858, 0.78115, 0.00529]}
  - {name: foot.R, parent: lowerleg.R, head: [-0.74858, 0.78115, 0.00529], tail: [-0.81134, 0.34758, 1.67306]}
sensor: nite15
drive:            # rig joint: [from, to] sensor joints whose direction the bone follows
  hips: [R_HIP, L_HIP]
  spine: [PELVIS, TORSO]
  chest: [TORSO, NECK]
  neck: [NECK, HEAD]
  clavicle.L: [NECK, L_SHOULDER]
  upperarm.L: [L_SHOULDER, L_ELBOW]
  lowerarm.L: [L_ELBOW, L_HAND]
  clavicle.R: [NECK, R_SHOULDER]
  upperarm.R: [R_SHOULDER, R_ELBOW]
  lowerarm.R: [R_ELBOW, R_HAND]
  upperleg.L: [L_HIP, L_KNEE]
  lowerleg.L: [L_KNEE, L_FOOT]
  upperleg.R: [R_HIP, R_KNEE]
  lowerleg.R: [R_KNEE, R_FOOT]
landmarks:        # sensor joint: rig joint (its head), or {joint, at: fraction} / {joint, position}
  HEAD: {joint: head, at: 0.5}
  NECK: {joint: chest, position: [0.00000, 12.85441, -0.21477]}
  TORSO: chest
  L_SHOULDER: upperarm.L
  L_ELBOW: lowerarm.L
  L_HAND: hand.L
  L_HIP: upperleg.L
  L_KNEE: lowerleg.L
  L_FOOT: foot.L
  R_SHOULDER: upperarm.R
  R_ELBOW: lowerarm.R
  R_HAND: hand.R
  R_HIP: upperleg.R
  R_KNEE: lowerleg.R
  R_FOOT: foot.R
