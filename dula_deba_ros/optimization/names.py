"""Names of the optimizer's models and solvers, importable without torch or scipy."""

# What a postural optimization can minimize: the shipped networks, the smooth relaxation, or
# the exact scores (gradient-free solvers only).
MODELS = ('dula', 'deba', 'soft', 'rula', 'reba')
SOLVERS = ('slsqp', 'cem')
