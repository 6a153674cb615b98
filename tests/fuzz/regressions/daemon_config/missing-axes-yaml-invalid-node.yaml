bus: {interface: can0}
cycle: {period_us: 1000}
