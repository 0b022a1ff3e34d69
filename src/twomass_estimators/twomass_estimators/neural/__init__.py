"""Neural estimators of w2 and ms (the paper's sections 3-4): data, networks, training.

Importing this package imports nothing heavy; ``infer`` and ``features`` are numpy-only,
while ``nets``, ``lm``, ``train`` and ``prune`` bring in torch.
"""
