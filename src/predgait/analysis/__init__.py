"""predgait.analysis: post-processing of a solved gait cycle (docs/formulation.md, "Gait measures").

Modules:
    metrics     pure metric functions on time-major arrays (COT, stride, step width, speed,
                heel-strike cycle reconstruction, knee RMSE, stance knee flexion)
    trajectory  :class:`GaitTrajectory` (named, unit-tagged unpack + outputs), xarray / NetCDF
    export      OpenSim kinematics .mot, GRF .mot + ExternalLoads .xml (centre of pressure)
    figures     Fig-2-style PNG panels against the measured mean ± 2 SD
    report      :func:`write_results` — the results folder and ``summary.json``
    summary_schema  ``summary_schema.json``: units and definition of every summary key
    measures    gait measures defined once for a predicted and a measured cycle
    html_report ``report.html`` of a run and of a study (Jinja2 templates in ``templates/``)
    compare     :func:`compare_summaries` — markdown table over scenarios
"""
from .compare import compare_summaries  # noqa: F401
from .report import gait_metrics, write_results  # noqa: F401
from .trajectory import GaitTrajectory, read_netcdf  # noqa: F401
