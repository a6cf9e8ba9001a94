__version__ = "0.2.0"  # 0.2: the MuJoCo C engine, exponential-Euler CPG, speed along the heading (outputs of 0.1 do not resume)
