set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'check-dam-spacing-energy-4688468b5a64.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 4688468b5a64: energies'
plot 'check-dam-spacing-energy-4688468b5a64.dat' using 1:2 with lines title 'E_K', 'check-dam-spacing-energy-4688468b5a64.dat' using 1:3 with lines title 'E_P', 'check-dam-spacing-energy-4688468b5a64.dat' using 1:4 with lines title 'E_D'
set output 'check-dam-spacing-flow-4688468b5a64.png'
set ylabel 'flow rate (m3/s)'
set title 'case 4688468b5a64: flow rate at each plane'
plot 'check-dam-spacing-flow-4688468b5a64.dat' index 0 using 1:2 with lines title 'p1', 'check-dam-spacing-flow-4688468b5a64.dat' index 1 using 1:2 with lines title 'p2'
