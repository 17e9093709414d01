"""The review layer of Passage: what a run leaves to look at afterwards.

`review.logger.RerunLogger` writes a session and its planning into a Rerun
recording (``.rrd``): the scene (`review.scene_log`), the capture
(`review.capture_log`) and the pipeline's stages (`review.pipeline_log`).
`review.picture` draws a plan as a PNG without the viewer, and
`review.viewer` opens a recording in the Rerun viewer of this environment.
"""
