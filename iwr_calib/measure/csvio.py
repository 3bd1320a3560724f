"""Reading and writing measurement files, and writing outputs safely.

Measurement file format (a contract: users' scripts depend on it)
------------------------------------------------------------------
A CSV file with a header line and one row per measured configuration, for every robot family:
the readings are the family's (:class:`~iwr_calib.measure.reading_columns.ReadingColumns`), the
other columns are the same for all.  Values are SI (metres, radians) unless read with
``units="mm-deg"``.  Known columns:

==================  ==========================================================================
IWR readings
``q1,q2,q3,q4``     carriage joint readings (m, m, rad, rad); required
``l1..l6``          leg length readings (m); required unless ``require_legs=False``
serial readings
``<joint name>``    one column per moving joint, named as in the URDF (m for a prismatic
                    joint, else rad); required (:func:`iwr_calib.serial.csvdata.serial_columns`)
every family
``x,y,z``           measured tool position in the measurement frame M (m); all or none.  For a
                    serial robot: target 1 (empty cells: not seen, as ``x1,y1,z1``)
``qx,qy,qz,qw``     measured tool orientation, unit quaternion, scalar last; all or none,
                    only together with ``x,y,z`` (absent for position-only data)
``xk,yk,zk``        target k (1, 2, ...) in M (m), ``qxk..qwk`` its orientation (a frame
                    target); a target's cells in a row are all empty (not seen) or all given
                    (:mod:`iwr_calib.measure.target_columns`, ``docs/targets.md``)
``fx,fy,fz``        the load on the tool frame T (the tip frame of a serial robot): force (N)
``mx,my,mz``        and moment about T's origin (N m), components in T; all six or none.
                    Always N and N m, also with ``units="mm-deg"``.  A row whose six cells
                    are empty has no load (zero wrench); a row with some of them empty is an
                    error.  :attr:`Measurements.wrench`
``station``         the tracker station the row is measured from: an integer or a name, kept
                    as text (:attr:`Measurements.station`); an empty cell is an error
IWR only
``r1..r6``          wire lengths (m), an alternative to (or companion of) the pose; all or none
==================  ==========================================================================

Any other column is kept, unconverted, in :attr:`Measurements.extra` (for instance a ``pose`` or
``set`` column; target columns are there too, as numbers with NaN for an empty cell).  Column
order is free.  Cells may be surrounded by spaces; a UTF-8 byte order mark (or UTF-16 with its
mark), blank lines and a ``;`` or tab separator are accepted.  A column without a name (a
trailing delimiter) is accepted when its cells are empty.  Column names are case-sensitive.
A robot's reading may not be named like one of the columns above
(:func:`~iwr_calib.measure.csv_columns.is_measurement_column`).

With ``units="mm-deg"`` (thesis style) lengths are millimetres and angles degrees (the IWR's
``q1,q2,l1..l6,x,y,z,r1..r6`` mm and ``q3,q4`` deg; a serial robot's prismatic joints mm, its
other joints deg, its targets mm); they are converted to SI on reading.  The wrench and the
extra columns are never converted.

Rows are numbered from 1 starting at the line after the header (the header is not counted):
"row 7" is the 7th line after the header line, blank lines included, for every family and for
the desired-poses files (:func:`iwr_calib.deploy.poses.read_table`).  Every problem in a file
raises :class:`~iwr_calib.errors.InputError` whose one-line message names the file, the row and
the column, e.g. ``data.csv: row 7, column l3: 'abc' is not a number``.

Files larger than :data:`MAX_BYTES` (512 MiB) or with more than :data:`MAX_ROWS` data rows are
refused; reading is streamed (memory about the size of the file).  Outputs are written with
:mod:`iwr_calib.files` (atomic, never over an input).

The implementation lives in :mod:`~iwr_calib.measure.csv_columns` (names),
:mod:`~iwr_calib.measure.reading_columns` (a family's readings), :mod:`~iwr_calib.measure.csv_stream`
(bytes, limits, hash, records), :mod:`~iwr_calib.measure.csv_header`,
:mod:`~iwr_calib.measure.csv_read` (rows; the fast path), :mod:`~iwr_calib.measure.csv_cells`
(numbers, units), :mod:`~iwr_calib.measure.csv_assemble`, :mod:`~iwr_calib.measure.target_columns`,
:mod:`~iwr_calib.measure.measurements` and :mod:`~iwr_calib.measure.csv_write`; this module is
the public face (the names below are kept).
"""

from __future__ import annotations

import os  # noqa: F401  (tests patch iwr_calib.measure.csvio.os.replace)

from iwr_calib.files import atomic_write_text, check_output_path, file_sha256  # noqa: F401  (re-exported)
from iwr_calib.measure.csv_cells import (  # noqa: F401
    _MAX_ANGLE_RAD,
    _MAX_LEG_M,
    _MAX_LENGTH_M,
    _MIN_LEG_MM,
    _QUAT_EXACT,
    _QUAT_TOL,
    _check_units,
    _extra_column,
    _normalize_quaternions,
    _number,
)
from iwr_calib.measure.csv_columns import (  # noqa: F401
    _ANGLES,
    _KNOWN,
    _L,
    _NONFINITE,
    _NUMBER,
    _O,
    _P,
    _Q,
    _R,
    _RANGE_KEYS,
    STATION,
    UNITS,
    WRENCH,
    _cell,
    is_measurement_column,
)
from iwr_calib.measure.csv_header import map_header as _map_header  # noqa: F401
from iwr_calib.measure.csv_read import (  # noqa: F401
    MAX_BYTES,
    MAX_ROWS,
    _records,
    _sniff_delimiter,
    read_measurements,
)
from iwr_calib.measure.reading_columns import IWR_COLUMNS, ReadingColumns, iwr_columns  # noqa: F401
from iwr_calib.measure.csv_write import _format_value, write_measurements  # noqa: F401
from iwr_calib.measure.measurements import Measurements

__all__ = [
    "IWR_COLUMNS",
    "MAX_BYTES",
    "MAX_ROWS",
    "STATION",
    "UNITS",
    "WRENCH",
    "Measurements",
    "ReadingColumns",
    "is_measurement_column",
    "iwr_columns",
    "read_measurements",
    "write_measurements",
]
