set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-cost.png'
set key inside top right
set xlabel 'simulated time (s)'
set ylabel 'wall time per step (ms)'
set title 'convergence: wall time per step (at the load of each run)'
plot 'convergence-cost.dat' index 0 using 1:2 with lines title 'numerics.cfl=0.2 numerics.sound_speed=35 resolution.dx=0.01', 'convergence-cost.dat' index 1 using 1:2 with lines title 'numerics.cfl=0.2 numerics.sound_speed=35 resolution.dx=0.007', 'convergence-cost.dat' index 2 using 1:2 with lines title 'numerics.cfl=0.2 numerics.sound_speed=35 resolution.dx=0.005', 'convergence-cost.dat' index 3 using 1:2 with lines title 'numerics.cfl=0.4 numerics.sound_speed=35 resolution.dx=0.01', 'convergence-cost.dat' index 4 using 1:2 with lines title 'numerics.cfl=0.3 numerics.sound_speed=35 resolution.dx=0.01', 'convergence-cost.dat' index 5 using 1:2 with lines title 'numerics.cfl=0.2 numerics.sound_speed=25 resolution.dx=0.01', 'convergence-cost.dat' index 6 using 1:2 with lines title 'numerics.cfl=0.2 numerics.sound_speed=50 resolution.dx=0.01'
