"""``rb_bullet.experiments.robots_study`` as a script: the four structures with either robot (docs/robots.md)."""
if __name__ == "__main__":  # one BLAS thread, set before numpy loads
    from rb_bullet.startup import one_blas_thread
    one_blas_thread()

    from rb_bullet.experiments.robots_study import main

    raise SystemExit(main())
