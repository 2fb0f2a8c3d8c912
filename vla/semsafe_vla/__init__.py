"""semsafe_vla — the GF-VLA reference planner of semsafe.

Synthetic demonstrations (tasks) → information-theoretic cues (cues) → temporal scene graph
(graph) → language-conditioned transformer (model, train) → behaviour tree, per-arm waypoints,
arm assignment and the filter's scene JSON (plan, bt, assign). HR-Align (eq 13) in hralign.
"""
__all__ = ["tasks", "cues", "graph", "assign", "features", "bt", "plan"]
