"""The plotly figures of the dashboard's views, built from plain arrays."""
