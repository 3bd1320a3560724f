"""Reading and writing measurement files, and writing outputs safely.

Measurement file format (a contract: users' scripts depend on it)
------------------------------------------------------------------
A CSV file with a header line and one row per measured configuration.  Values are SI (metres,
radians) unless read with ``units="mm-deg"``.  Known columns:

==================  ==========================================================================
``q1,q2,q3,q4``     carriage joint readings (m, m, rad, rad); required
``l1..l6``          leg length readings (m); required unless ``require_legs=False``
``x,y,z``           measured tool position in the measurement frame M (m); all or none
``qx,qy,qz,qw``     measured tool orientation, unit quaternion, scalar last; all or none,
                    only together with ``x,y,z`` (absent for position-only data)
``r1..r6``          wire lengths (m), an alternative to (or companion of) the pose; all or none
==================  ==========================================================================

Any other column is kept, unconverted, in :attr:`Measurements.extra` (for instance a ``pose`` or
``set`` column).  Column order is free.  Cells may be surrounded by spaces; a UTF-8 byte order
mark, blank lines and a ``;`` or tab separator are accepted.  Column names are case-sensitive.

With ``units="mm-deg"`` (thesis style) ``q1,q2,l1..l6,x,y,z,r1..r6`` are millimetres and
``q3,q4`` degrees; they are converted to SI on reading.  Extra columns are never converted.

Rows are numbered from 1 starting at the line after the header (the header is not counted):
"row 7" is the 7th line after the header line.  Every problem in a file raises
:class:`~iwr_calib.errors.InputError` whose one-line message names the file, the row and the
column, e.g. ``data.csv: row 7, column l3: 'abc' is not a number``.

Files larger than :data:`MAX_BYTES` (512 MiB) or with more than :data:`MAX_ROWS` data rows are
refused; reading is streamed (memory about the size of the file).  Outputs are written with
:mod:`iwr_calib.files` (atomic, never over an input).

The implementation lives in :mod:`~iwr_calib.measure.csv_columns` (names, header),
:mod:`~iwr_calib.measure.csv_cells` (numbers, units, ranges), :mod:`~iwr_calib.measure.measurements`,
:mod:`~iwr_calib.measure.csv_read` and :mod:`~iwr_calib.measure.csv_write`; this module is the
public face (the names below are kept).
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
