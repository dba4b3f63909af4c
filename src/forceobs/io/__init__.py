"""Reading and writing: joint logs as they come (NPZ, CSV, column maps for vendor CSVs, ROS 2
bags; joint names checked), results in chunks, atomic files and output folders that never lose a
user's file.

:mod:`.log` (``JointLog``, ``load_log``), :mod:`.columns`, :mod:`.bags`, :mod:`.chunked`,
:mod:`.files` (``atomic_path``, ``output_folder``, ``jsonable``).
"""

from forceobs.io.files import atomic_path, jsonable, output_folder
from forceobs.io.log import JointLog, load_log

__all__ = ["JointLog", "atomic_path", "jsonable", "load_log", "output_folder"]
