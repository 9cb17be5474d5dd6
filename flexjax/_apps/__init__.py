"""The applications behind the command line: the demo, the gust sweep and campaign jobs, the linear jobs, the
wing sizing job, the report and their figures."""
