"""Input and output: VTK time series for ParaView."""
