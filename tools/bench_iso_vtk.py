#!/usr/bin/python3
"""VTK's side of the iso benchmark (Debian's python3-vtk9): vtkFlyingEdges3D on the same
file, level and thread count as bench_iso. Prints the median of 7 extractions.
   /usr/bin/python3 tools/bench_iso_vtk.py FILE LEVEL_IN_FILE_UNITS THREADS"""
import statistics
import sys
import time

import vtk

path, level, threads = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
smp = vtk.vtkSMPTools()
smp.SetBackend("STDThread")
smp.Initialize(threads)
reader = vtk.vtkNIFTIImageReader()
reader.SetFileName(path)
t0 = time.perf_counter()
reader.Update()
load_s = time.perf_counter() - t0
times = []
tris = 0
for _ in range(7):
    fe = vtk.vtkFlyingEdges3D()
    fe.SetInputConnection(reader.GetOutputPort())
    fe.SetValue(0, level)
    fe.ComputeNormalsOn()
    t0 = time.perf_counter()
    fe.Update()
    times.append(time.perf_counter() - t0)
    tris = fe.GetOutput().GetNumberOfPolys()
print(f"vtk {vtk.vtkVersion.GetVTKVersion()} backend {smp.GetBackend()} threads {smp.GetEstimatedNumberOfThreads()}: "
      f"vtkFlyingEdges3D median {statistics.median(times):.4f} s over 7, {tris} triangles; "
      f"vtkNIFTIImageReader {load_s:.4f} s")
print(f"csv,vtk_flying_edges,{threads},{statistics.median(times):.4f}")
