set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'check-dam-spacing-cost.png'
set key inside top right
set xlabel 'simulated time (s)'
set ylabel 'wall time per step (ms)'
set title 'check-dam-spacing: wall time per step (at the load of each run)'
plot 'check-dam-spacing-cost.dat' index 0 using 1:2 with lines title 'rules.check_dam_spacing.n=0.5', 'check-dam-spacing-cost.dat' index 1 using 1:2 with lines title 'rules.check_dam_spacing.n=0.6667', 'check-dam-spacing-cost.dat' index 2 using 1:2 with lines title 'rules.check_dam_spacing.n=0.75'
