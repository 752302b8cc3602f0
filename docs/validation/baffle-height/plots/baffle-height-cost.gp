set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'baffle-height-cost.png'
set key inside top right
set xlabel 'simulated time (s)'
set ylabel 'wall time per step (ms)'
set title 'baffle-height: wall time per step (at the load of each run)'
plot 'baffle-height-cost.dat' index 0 using 1:2 with lines title 'baffles.height=0.12 material.friction_angle=27.5', 'baffle-height-cost.dat' index 1 using 1:2 with lines title 'baffles.height=0.25 material.friction_angle=27.5', 'baffle-height-cost.dat' index 2 using 1:2 with lines title 'baffles.height=0.08 material.friction_angle=27.5', 'baffle-height-cost.dat' index 3 using 1:2 with lines title 'baffles.height=0.16 material.friction_angle=27.5', 'baffle-height-cost.dat' index 4 using 1:2 with lines title 'baffles.height=0.2 material.friction_angle=27.5'
