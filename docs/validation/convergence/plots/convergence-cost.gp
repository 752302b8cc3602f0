set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-cost.png'
set key inside top right
set xlabel 'simulated time (s)'
set ylabel 'wall time per step (ms)'
set title 'convergence: wall time per step (at the load of each run)'
plot 'convergence-cost.dat' index 0 using 1:2 with lines title 'resolution.dx=0.01', 'convergence-cost.dat' index 1 using 1:2 with lines title 'resolution.dx=0.007', 'convergence-cost.dat' index 2 using 1:2 with lines title 'resolution.dx=0.005'
