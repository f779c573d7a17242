site_name: rb_bullet
site_description: FireAnt3D swarms building structures with ReactiveBuild, in PyBullet
repo_name: rb_bullet
docs_dir: docs
# site/ is the default build folder; it is ignored by git (.gitignore)
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            # the package documents related arguments together ("gait, exe, fem: ..."), and its
            # annotations are in the signatures where they are given
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

# the build fails on a broken link or a missing anchor (mkdocs build --strict)
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# results_note.md and results100_note.md are the hand-written parts tools/results.py puts into the scorecards
# (results10.md, results.md); the pages show them there
exclude_docs: |
  results_note.md
  results100_note.md

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Using rb_bullet from Python: library.md
  - User guide:
      - Scenarios and scenario files: scenarios.md
      - Mesh environments: meshes.md
      - "Robots: FireAnt3D and a lattice module": robots.md
      - Outputs and what a run guarantees: outputs.md
  - The model and the paper: model.md
  - Results:
      - Summary: results-summary.md
      - "Scorecard, 100 a cell (generated)": results.md
      - "Scorecard, 10 a cell (generated)": results10.md
      - "Readings side by side (generated)": fidelity.md
      - "Shapes (generated)": shapes.md
      - "The matrix at 100 seeds": matrix100.md
      - Forces under other truss readings: fidelity/resolve.md
  - Experiments:
      - Overview: experiments.md
      - Several robots at once: crowd.md
      - Bond strength: bonds.md
      - Geometry: geometry.md
  - Speed:
      - Summary: speed-summary.md
      - Measurements: speed.md
      - "The climb's cost": speed_climb.md
  - API reference:
      - Overview: api/index.md
      - rb_bullet.api: api/api.md
      - rb_bullet.core.registry: api/registry.md
      - rb_bullet.core.config: api/config.md
      - rb_bullet.core.readings: api/readings.md
      - rb_bullet.core.robots: api/robots.md
      - rb_bullet.core.cube: api/cube.md
      - rb_bullet.core.lattice_build: api/lattice_build.md
      - rb_bullet.sim.build: api/build.md
      - rb_bullet.core.join: api/join.md
      - rb_bullet.core.output: api/output.md
      - rb_bullet.core.structure: api/structure.md
      - rb_bullet.core.truss: api/truss.md
      - rb_bullet.core.recruitment: api/recruitment.md
      - rb_bullet.core.bonds: api/bonds.md
      - rb_bullet.core.mesh: api/mesh.md
      - rb_bullet.experiments.grid: api/grid.md
      - rb_bullet.experiments.sweep: api/sweep.md
      - rb_bullet.experiments.records: api/records.md
      - rb_bullet.experiments.analysis: api/analysis.md
      - rb_bullet.experiments.archive: api/archive.md
      - rb_bullet.media.scene: api/scene.md
  - Architecture: architecture.md
  - Changelog: changelog.md
  - Appendix:
      - "Lab notebook: the readings": fidelity_note.md
