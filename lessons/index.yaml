lessons:
  - what-dynamics-adds
  - configuration-space
  - virtual-displacements
  - generalized-forces
  - constraint-forces
  - dalembert
