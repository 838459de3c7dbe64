"""Controllers: pure algorithms with ``update(est, sp, t_s, dt, out)``, no I/O."""
