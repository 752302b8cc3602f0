set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'check-dam-spacing-energy-3b6162097630.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 3b6162097630: energies'
plot 'check-dam-spacing-energy-3b6162097630.dat' using 1:2 with lines title 'E_K', 'check-dam-spacing-energy-3b6162097630.dat' using 1:3 with lines title 'E_P', 'check-dam-spacing-energy-3b6162097630.dat' using 1:4 with lines title 'E_D'
set output 'check-dam-spacing-flow-3b6162097630.png'
set ylabel 'flow rate (m3/s)'
set title 'case 3b6162097630: flow rate at each plane'
plot 'check-dam-spacing-flow-3b6162097630.dat' index 0 using 1:2 with lines title 'p1', 'check-dam-spacing-flow-3b6162097630.dat' index 1 using 1:2 with lines title 'p2'
