"""reliocc: accuracy and reliability of camera-based 3D semantic occupancy, and the ReliOcc method."""

__version__ = "0.1.0"
