# human_female.obj: skeleton embedded by `depthpuppet rig import` (no skeleton in the file);
# mesh and joints in dm (units), bone-heat weights. Licence: URLs.
name: opengameart_female
units: dm
up: +y
forward: +z
mesh: human_female.obj
joints:
  - {name: hips, parent: null, head: [0.00418, 9.25401, 0.19032], tail: [0.00000, 9.72792, 0.09049]}
  - {name: spine, parent: hips, head: [0.00000, 9.72792, 0.09049], tail: [0.00000, 10.82157, 0.29799]}
  - {name: chest, parent: spine, head: [0.00000, 10.82157, 0.29799], tail: [0.00000, 12.89949, -0.13841]}
  - {name: neck, parent: chest, head: [0.00000, 12.89949, -0.13841], tail: [0.00000, 14.01277, -0.13841]}
  - {name: head, parent: neck, head: [0.00000, 14.01277, -0.13841], tail: [0.00000, 17.12819, -0.13841]}
  - {name: clavicle.L, parent: chest, head: [0.20553, 12.21439, 0.82033], tail: [0.85637, 12.38566, 0.47778]}
  - {name: upperarm.L, parent: clavicle.L, head: [0.85637, 12.38566, 0.47778], tail: [2.11759, 10.94394, -0.21361]}
  - {name: lowerarm.L, parent: upperarm.L, head: [2.11759, 10.94394, -0.21361], tail: [3.03904, 9.73096, -0.22477]}
  - {name: hand.L, parent: lowerarm.L, head: [3.03904, 9.73096, -0.22477], tail: [3.28412, 9.04335, 0.27961]}
  - {name: upperleg.L, parent: hips, head: [0.89130, 9.25401, 0.19024], tail: [0.79571, 5.14440, 0.26392]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.79571, 5.14440, 0.26392], tail: [0.78034, 0.77146, 0.00768]}
  - {name: foot.L, parent: lowerleg.L, head: [0.78034, 0.77146, 0.00768], tail: [0.79616, 0.34328, 1.66572]}
  - {name: clavicle.R, parent: chest, head: [-0.20553, 12.21439, 0.82033], tail: [-0.85637, 12.38566, 0.47778]}
  - {name: upperarm.R, parent: clavicle.R, head: [-0.85637, 12.38566, 0.47778], tail: [-2.10874, 10.94067, -0.21308]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-2.10874, 10.94067, -0.21308], tail: [-3.03044, 9.73055, -0.22367]}
  - {name: hand.R, parent: lowerarm.R, head: [-3.03044, 9.73055, -0.22367], tail: [-3.27622, 9.04510, 0.28029]}
  - {name: upperleg.R, parent: hips, head: [-0.88294, 9.25401, 0.19041], tail: [-0.78899, 5.14440, 0.26419]}
  - {name: lowerleg.R, parent: upperleg.R, head: [-0.78899, 5.14440, 0.26419], tail: [-0.77573, 0.77146, 0.00786]}
  - {name: foot.R, parent: lowerleg.R, head: [-0.77573, 0.77146, 0.00786], tail: [-0.79177, 0.34328, 1.66589]}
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
  NECK: {joint: chest, position: [0.00000, 12.38566, 0.47778]}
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
