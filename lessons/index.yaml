# The course order: one slug per lesson (lessons/NN-<slug>.md); 'notation' is a reference page
# (kind: reference), shown first and not numbered.
lessons:
  - notation
  - what-dynamics-adds
  - configuration-space
  - virtual-displacements
  - generalized-forces
  - constraint-forces
  - dalembert
  - euler-lagrange
  - rigid-body-kinetic-energy
  - mass-matrix
  - christoffel-coriolis
  - canonical-form
  - mobile-robot
  - mobile-robot-matrix-form
  - acrobot
  - identification
