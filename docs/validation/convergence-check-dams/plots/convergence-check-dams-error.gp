set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-check-dams-error.png'
set logscale xy
set xlabel 'wall time (s)'
set ylabel 'relative error against the Richardson value (-)'
set title 'convergence-check-dams: error against wall time'
plot 'convergence-check-dams-error.dat' index 0 using 1:2 with linespoints title 'energy.dissipated_final_j '
