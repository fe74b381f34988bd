"""File formats: the typed models' building blocks, bounded YAML reading, errors by key path.

The mission (``gcs/mission_file.py``) and scenario (``planner/scenario_file.py``) formats are
pydantic models built from :mod:`~fcdapf_mav.fileformat.fields`; a file is read by
:func:`~fcdapf_mav.fileformat.yaml_reader.read_yaml` within :mod:`~fcdapf_mav.fileformat.limits`,
validated against its model, and the first problem comes out as a
:class:`~fcdapf_mav.fileformat.problems.FormatError` (key path, value, expected). This package sits
at the top because the planner and the ground station both use it and must not import each other;
it imports only pydantic and PyYAML.
"""
