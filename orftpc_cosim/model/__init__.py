"""The plant on the controller side: quarter-car parameters and matrices, the polytopic LPV
model, its scheduling and normalization (method.md sections 1-2)."""
