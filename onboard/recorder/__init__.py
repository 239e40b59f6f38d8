"""Impact recordings as MCAP files: the only package that imports mcap.

``write_impact`` / ``read_recording`` work on a path or a stream; ``Recorder`` owns the recordings
folder (crash-safe writing, recovery of files a crash cut short, listing).
"""

from onboard.recorder.folder import Recorder
from onboard.recorder.reader import RecordingContents, read_recording
from onboard.recorder.record import ImpactRecord, LogLine
from onboard.recorder.writer import write_impact

__all__ = ["ImpactRecord", "LogLine", "Recorder", "RecordingContents", "read_recording",
           "write_impact"]
