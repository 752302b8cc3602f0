set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-check-dams-error.png'
set key below horizontal
set logscale xy
set xlabel 'wall time (s)'
set ylabel 'relative error against the Richardson value (-)'
set title 'convergence-check-dams: error against wall time'
plot 'convergence-check-dams-error.dat' index 0 using 1:2 with linespoints title 'flow_plane.p2.volume_m3', 'convergence-check-dams-error.dat' index 1 using 1:2 with linespoints title 'runout_m', 'convergence-check-dams-error.dat' index 2 using 1:2 with linespoints title 'structure.dam1.static_force_n', 'convergence-check-dams-error.dat' index 3 using 1:2 with linespoints title 'structure.dam2.static_force_n'
