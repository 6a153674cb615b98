bus: {interface: can0}
cycle: {period_us: 1000}
axes:
  - node_id: 3
    limits: {rated_torque_nm: 35}
    sensors: {torque_nm_per_lsb: 0.01}
    controller: {torque_limit_nm: 30}
