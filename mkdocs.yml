site_name: closedchain
site_description: Control of closed kinematic chains with redundant actuation (Yun & Kumar 1991 and beyond)
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false
exclude_docs: |
  _gen/
  data/
  generated/

theme:
  name: material
  font: false                 # no Google fonts: the system's fonts (offline)
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    primary: indigo

hooks:
  - docs/_gen/hooks.py        # math to MathML at build time; the offline check

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details
  - pymdownx.snippets:
      base_path: [docs]
      check_paths: true

plugins:
  - search
  - autorefs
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
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2
            merge_init_into_class: true
            show_if_no_docstring: true

nav:
  - Home: index.md
  - Theory: theory.md
  - Tutorials:
      - tutorials/index.md
      - reproduce: tutorials/reproduce.md
      - simulate: tutorials/simulate.md
      - validate: tutorials/validate.md
      - compare: tutorials/compare.md
      - sweep: tutorials/sweep.md
      - animate: tutorials/animate.md
      - view: tutorials/view.md
      - Bring your own mechanism: tutorials/own_mechanism.md
  - Gallery:
      - gallery/index.md
      - paper_line: gallery/paper_line.md
      - paper_circle: gallery/paper_circle.md
      - dual_arm_box: gallery/dual_arm_box.md
      - three_finger_disc: gallery/three_finger_disc.md
      - heavy_five_bar: gallery/heavy_five_bar.md
      - biped_stance: gallery/biped_stance.md
      - sweep_line: gallery/sweep_line.md
      - paper_circle_actuator_loss: gallery/paper_circle_actuator_loss.md
      - dual_arm_box_friction: gallery/dual_arm_box_friction.md
      - panda_box_lift_turn: gallery/panda_box_lift_turn.md
      - ur5_box_circle: gallery/ur5_box_circle.md
      - three_finger_ball: gallery/three_finger_ball.md
  - Results:
      - The paper's claims: results/claims.md
      - Against the alternatives: results/comparison.md
      - Benchmarks: results/benchmarks.md
  - API reference:
      - api/index.md
      - closedchain: api/closedchain.md
      - closedchain.model: api/model.md
      - closedchain.control: api/control.md
      - closedchain.simulation: api/simulation.md
      - closedchain.analysis: api/analysis.md
      - closedchain.interfaces: api/interfaces.md
