"""The mission in 3D for Foxglove: the live view (``python -m scripts.view3d``), the export of
a recording (``scripts/export_foxglove.py``), the animation from above (``animate``) and the
layout (``layout``), all drawn from one ``Scene`` of the mission's messages."""
