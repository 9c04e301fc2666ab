site_name: flexjoint
site_description: Modelling, simulation and control of elastic-joint robots
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - User guide:
      - Reproducing the paper: reproduction.md
      - Controllers: controllers.md
      - Robots and run configurations: cli.md
      - Your own robot, end to end: robots.md
      - Scenarios and sweeps: scenarios-and-sweeps.md
      - Results and runs: results-and-runs.md
      - Identification: identification.md
      - Deploying a controller: deploy.md
  - File reference:
      - Overview: reference/index.md
      - Robot file: reference/robot-file.md
      - Run file: reference/run-file.md
      - Scenario file: reference/scenario-file.md
      - Sweep file: reference/sweep-file.md
      - Trajectories: reference/trajectories.md
      - Controller options: reference/controller-options.md
  - Design: DESIGN.md
  - API reference:
      - Overview: api/index.md
      - flexjoint: api/flexjoint.md
      - flexjoint.compiler: api/compiler.md
      - flexjoint.robot: api/robot.md
      - flexjoint.trajectory: api/trajectory.md
      - flexjoint.control: api/control.md
      - flexjoint.sim: api/sim.md
      - flexjoint.experiments: api/experiments.md
      - flexjoint.sweep: api/sweep.md
      - flexjoint.identify: api/identify.md
      - flexjoint.deploy: api/deploy.md
      - flexjoint.report: api/report.md
