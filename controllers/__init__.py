"""Controllers for cvt-casadi models (they use built Models, never re-typed physics)."""
