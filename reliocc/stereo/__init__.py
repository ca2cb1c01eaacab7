"""Classical stereo depth for the occupancy models: OpenCV StereoSGBM on rectified ``image_2`` / ``image_3``.

Modules (this package file imports nothing): ``settings`` (``StereoSettings``, the matcher and depth
range, with the reason for every default), ``matcher`` (``disparity``), ``geometry``
(``depth_from_disparity``, ``ray_lengths``), ``depth`` (``stereo_depth``: the left camera's depth
along each pixel's ray, ``inf`` where the matcher found nothing or the depth is out of range),
``diagnostics`` (``depth_errors`` / ``summary``: tallies against a dense or sparse reference that
add across frames), ``preview`` (``depth_preview``), ``tree`` (the stereo depth of every frame of a
SemanticKITTI tree, written as ``stereo_2/`` beside ``image_2/``). See ``docs/stereo.md``.
"""
