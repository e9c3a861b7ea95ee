"""Walking a jaxpr, for tests that check what a traced program contains."""


def equations(jaxpr):
    """Every equation of ``jaxpr`` and of the jaxprs nested in its equations (loop bodies,
    branches, inner ``jit``s), outer ones first."""
    for eqn in jaxpr.eqns:
        yield eqn
        for v in eqn.params.values():
            for sub in v if isinstance(v, (tuple, list)) else (v,):
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    yield from equations(inner)
