set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-error.png'
set logscale xy
set xlabel 'wall time (s)'
set ylabel 'relative error against the Richardson value (-)'
set title 'convergence: error against wall time'
plot 'convergence-error.dat' index 0 using 1:2 with linespoints title 'gauge.g1.front_velocity_mps', 'convergence-error.dat' index 1 using 1:2 with linespoints title 'structure.row1.b1.static_force_n', 'convergence-error.dat' index 2 using 1:2 with linespoints title 'structure.row1.b2.static_force_n', 'convergence-error.dat' index 3 using 1:2 with linespoints title 'structure.row1.b3.static_force_n', 'convergence-error.dat' index 4 using 1:2 with linespoints title 'structure.row1.static_force_n'
