"""The Dipolar Navigation Function planner: G_i, Phi_i and its gradients, the law (3)-(5)."""
